"""Face acting on koma: the mouth, the eyes, the gaze and the brows, one module each.

Each part has a ``plan_*`` entry that `sakuga_render.plan.build_plan` calls
with the rig's parameters, the motion, the settings and the body's time map;
it returns the part's channels and its plan (`MouthPlan`, `EyePlan`,
`GazePlan`, `BrowPlan`), which `sakuga_render.plan.Plan` carries. The data
flows one way: the sound's analysis (`sakuga_render.audio`) and the shape
levels (`sakuga_render.shapes`) into the parts, the parts into the plan.
Beside them: `darts` (the quick moves of the gaze and brows), `vowels` (the
sounds of a line of dialogue) and `phones` (the sounds heard in a recording).
"""

"""Spine skeletons without I/O: the data model every reader produces and the pose math.

* `model`: the setup data (bones, slots, skins, attachments, constraints) and
  animations (timelines as channels) that the readers in
  `sakuga_render.io.spine` produce;
* `bones`: a bone's world transform from its local values and its parent's
  (every inheritance mode);
* `curves`: timeline curves (linear, stepped, Bezier as the runtimes sample it)
  and `SpineChannel`, a timeline of one value;
* `constraints`: the update order and the IK, transform and path constraints;
* `physics`: the physics constraints' spring simulation;
* `mesh`: mesh geometry, deform timelines and weighted vertices.

The loaders (JSON, atlas, images) and the exporter are `sakuga_render.io.spine`.
"""

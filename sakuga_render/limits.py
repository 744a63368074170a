"""The documented size limits of every input (docs/cli.md, "Robustness").

Each limit is checked while the inputs are read, before any output exists,
with a one-line message naming the file, the field and the limit.
"""

from __future__ import annotations

import os

#: Output frames of one shot: two hours at 24 fps. A plan holds every channel's value on
#: every frame, so this bounds its memory (about 200 bytes a frame for the sample rig).
MAX_FRAMES = 2 * 3600 * 24
#: Width or height of a rig's canvas (pixels).
MAX_CANVAS_SIDE = 16384
#: Pixels of a rig's canvas (8192 x 8192): one RGBA frame is then at most 256 MiB, and
#: its half-float EXR copy 512 MiB.
MAX_CANVAS_PIXELS = 8192 * 8192
#: Render worker processes (``--jobs``): each holds the decoded part images, so a
#: mistyped 1000 would exhaust the memory; the larger of 64 and the core count.
MAX_JOBS = max(64, os.cpu_count() or 1)
#: Magnitude of a key's value or handle in a motion (a bone's px or degrees, a scale, a
#: parameter): far beyond any pose, and small enough that interpolating never overflows.
MAX_KEY_VALUE = 1e9
#: Pixels of one part image (8192 x 8192), checked from the header before decoding.
MAX_IMAGE_PIXELS = 64 * 1024 * 1024
#: Bytes of one request body to the review server (``review --serve``): a settings object is
#: well under a kilobyte, so a larger ``Content-Length`` is refused (413) before reading it.
MAX_REQUEST_BYTES = 1024 * 1024
#: Nesting of a request body's JSON: a settings object is one level deep.
MAX_REQUEST_JSON_DEPTH = 32
#: Seconds the review server waits on a client's socket (a request line, headers or a body
#: that does not arrive is answered 408 or dropped, never waited for without end).
REQUEST_TIMEOUT = 10.0
#: Pixels of a camera shot's character layer: what the camera sees of the character's
#: plane over the whole shot (its pan and zoom-out), composited once per drawing. 1 GiB of
#: RGBA; a 1920x1080 canvas zoomed out to 0.25 and panned across 4 canvases is 36 Mpx.
MAX_CAMERA_LAYER_PIXELS = 4 * MAX_CANVAS_PIXELS
#: Triangles of one Spine mesh attachment (a mesh drawn in Spine has hundreds; each
#: triangle is warped on every drawing, so a million would take minutes per frame).
MAX_MESH_TRIANGLES = 100_000
#: Physics steps per output frame of a Spine physics constraint (its ``fps`` over 24): the
#: spring is stepped in Python, so a step of 1e-9 s (40 million steps a frame) would hang.
#: 100 allows an ``fps`` of 2400 (Spine's default is 60).
MAX_PHYSICS_STEPS_PER_FRAME = 100
#: Images of one Spine sequence attachment (``sequence.count``).
MAX_SEQUENCE_IMAGES = 10_000
#: Notes of one shot (``NAME.notes.json``): a director's notes on frames and ranges. With
#: `MAX_NOTE_CHARS` the whole list stays under the review server's `MAX_REQUEST_BYTES`.
MAX_NOTES = 500
#: Characters of one note's text.
MAX_NOTE_CHARS = 1000

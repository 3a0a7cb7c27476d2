"""The one drawing code: top-down pictures of floors as RGB arrays, for every picture the
lab makes without a browser (the envs' `render()`, the theatre's videos, the dashboard's
exports) and the colours the dashboard's 3D scene shares. A layer of its own, just below
`env/`, so the environments draw their current decision without importing upward; it
imports nothing of the lab but itself.

    palette.py   the world's colours (RGB), the same in the browser and in a video
    frames.py    `Painter`: one or more floors (and their ISM layers) from snapshot dicts;
                 `FloorScene`, what stays the same on a floor; `caption`, a floor's line
"""

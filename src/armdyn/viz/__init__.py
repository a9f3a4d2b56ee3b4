"""The arm in the browser with meshcat: poses, motion, and the live explorer page.

``view`` (scenes, HTML pages, notebook views), ``explore`` and ``explore_data`` (the
explorer page and its data), ``server`` (serving them on 127.0.0.1), ``meshes`` (mesh
files read as data) and ``framing`` (the camera fitted to the robot).
"""

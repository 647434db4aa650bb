"""Scene analogy estimator (neural contextual scene maps, ICCV 2025), free of bpy.

See README.md in this folder for the modules and the Python API.
"""

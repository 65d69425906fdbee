"""Rendering: settings (plain data), the GL backend (the only GL importer), meshes, the scene graph,
clips, MP4 encoding, and what raters look at (pairs, contact sheets). Importing it loads no GL."""

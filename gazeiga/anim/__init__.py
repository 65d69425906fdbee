"""Animation: the scene as data, trajectories, the skeleton and its walk, the genome (the gaze
controller's parameters) and the gaze controller. Pure numpy: no GL, no files."""

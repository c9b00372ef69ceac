"""The robot process: one robot, its plant and its virtual coordinates (w1, ..., wm), talking only to its neighbours."""

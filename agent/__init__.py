"""The robot process: one robot, its plant and its (w1, w2), talking only to its neighbours."""

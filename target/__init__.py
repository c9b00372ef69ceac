"""The target process: publishes the target's pose; its motion models live in motion.py."""

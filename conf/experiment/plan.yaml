# @package _global_
# evaluate.py: plan grasps on one RGB-D pair and draw them (image=..., depth=...)
task_name: plan
pipeline: plan

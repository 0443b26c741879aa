"""The code behind the command-line entry points: ``train.py``, ``evaluate.py``, ``compare.py``,
``make demo``, and the default dataset they fall back on. Each pipeline is a function of its
config; the root scripts stay a few lines each."""

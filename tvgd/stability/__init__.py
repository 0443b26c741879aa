"""Grasp stability from tactile arrays (after "Robot Grasping System and Grasp Stability
Prediction Based on Flexible Tactile Sensor Array", Machines 2021).

- ``table``: tactile tables (CSV / HDF5) -> ``TactileTable`` (features, stable, groups);
- ``models``: SVC / KNN / LR / soft-voting ensemble as scikit-learn Pipelines, tuned variants,
  skops saving with a trusted-type list;
- ``studies``: image-wise and object-wise cross-validation, the training-ratio study, Tables 1-2;
- ``dataset``: the stability dataset simulated on the MuJoCo bench;
- ``closed_loop``: a grip controller that tightens until the model says stable, and its study;
- ``deploy``: the models on onnxruntime (the closed loop's p(stable)); ``fast``: the same from the
  fitted parameters, the benchmark's reference; ``figures``: the PNGs.
"""

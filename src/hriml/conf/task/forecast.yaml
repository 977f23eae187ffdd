# @package _global_
# hriml-train task=forecast (the default): the seed-001 pose forecaster; its settings are the data, model,
# optim, augment and evaluate keys of train.yaml.
task:
  name: forecast

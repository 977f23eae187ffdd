"""Training: the ``hriml-train`` tasks (``tasks``) and their one runner (``runner``), the LightningModules, losses,
metrics, evaluation and MLflow tracking."""

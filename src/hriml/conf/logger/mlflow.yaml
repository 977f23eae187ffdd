# MLflow 3: tracking_uri null = $MLFLOW_TRACKING_URI, else a local SQLite store sqlite:///<cwd>/mlruns/mlflow.db
enabled: true
experiment_name: hriml-forecast
tracking_uri: null
run_name: ${model.name}-s${seed}

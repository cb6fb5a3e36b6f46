"""Recording a run as a LeRobot dataset: its config, the features, the recorder and
cameras in the diagram, the dataset writer, and the session that ties them to a run's
trials (one episode each)."""

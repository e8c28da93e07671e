"""The estimators: from the robot's own sensors to the patient's motion and force."""

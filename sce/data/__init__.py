"""Data shipped with sce: measured_accuracy.json (see sce.accuracy), written by python -m validation.accuracy_data."""

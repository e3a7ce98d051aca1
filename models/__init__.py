"""Data package: scenario YAML files, robot and fixture models (installed as drake_prepush.models)."""

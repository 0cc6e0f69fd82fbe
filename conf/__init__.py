"""Hydra config groups of morti-lab (installed as the package ``morti_lab.conf``)."""

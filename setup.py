"""Packaging beyond what pyproject.toml can say: the repo's top-level ``urdf/`` folder (the
shipped arm specs and their URDFs) is installed as the resource package ``arm._shipped``, so a
wheel carries the arms and ``arm.model`` reads them with ``importlib.resources``."""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["arm*", "hand_eye*", "planning*"]), "arm._shipped"],
    package_dir={"arm._shipped": "urdf"},
    package_data={"*": ["*.yaml", "*.urdf"], "arm._shipped": ["*.yaml", "*.urdf"]},
)

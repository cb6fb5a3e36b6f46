"""drake_teleop's Drake package ``drake_teleop_models`` (see ``package.xml``).

This folder is installed as the import package ``drake_teleop_models`` so that its model
files travel inside the wheel; :func:`drake_teleop.common.models.models_dir` finds it with
``importlib.resources``. It holds no Python code.
"""

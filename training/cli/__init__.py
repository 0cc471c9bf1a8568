"""The ``mas-envs`` command line, the top layer: it names scenarios, controllers and trained
runs, loads runs through :mod:`training` and hands the policies to
:mod:`training.evaluation`."""

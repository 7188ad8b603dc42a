"""Robot-agnostic skills and motion generation, written against :mod:`skills.robot`."""

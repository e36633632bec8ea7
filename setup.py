"""The package layout, which pyproject.toml cannot express: one import package from three folders.

``sage.common`` is the top-level ``common/`` folder and ``sage.services`` the top-level ``services/``
folder (DESIGN.md rule 9: packaged without symlinks); ``package_dir`` maps the names to the folders.
The subpackages are discovered in each folder, so a new one needs no entry here.
"""

from setuptools import find_packages, setup

PACKAGE_DIRS = {"sage": "src/sage", "sage.common": "common", "sage.services": "services"}

setup(
    package_dir=PACKAGE_DIRS,
    packages=[
        f"{name}.{sub}" if sub else name
        for name, folder in PACKAGE_DIRS.items()
        for sub in ["", *find_packages(folder)]
    ],
)

"""Where hop_sim's configuration files are: the checkout's ``config/`` or ``share/hop_sim/config``.

``colcon build`` installs the repository's ``config/*.yaml`` and ``config/studies/*.yaml`` into
``share/hop_sim/config`` (setup.py), where ROS 2 tools expect a package's data and where the
ament index finds it; that is where the commands look. Only when hop_sim is not in the ament
index (the sources run straight from a checkout, ``PYTHONPATH=src/hop_sim``) is the checkout's
own ``config/`` read. With ``--symlink-install`` (``make setup``) the installed entries are
links to the checkout's files, so an edit shows at once; a file added to ``config/`` shows
after the next ``make setup``, which rebuilds when the list of config files changes.
"""

import pathlib

PACKAGE = "hop_sim"

# This file is src/hop_sim/hop_sim/share.py in a checkout; the checkout's root holds config/.
_CHECKOUT_ROOT = pathlib.Path(__file__).resolve().parents[3]


def _checkout_config_dir() -> pathlib.Path | None:
    """The checkout's ``config/`` when this module runs from a source tree, else None.

    An installed copy sits in ``.../site-packages/hop_sim/``, where no ``src/hop_sim/package.xml``
    is three levels up, so a copy that happens to lie under some ``config/`` is not mistaken
    for a checkout.
    """
    if (_CHECKOUT_ROOT / "src" / PACKAGE / "package.xml").is_file() and (_CHECKOUT_ROOT / "config").is_dir():
        return _CHECKOUT_ROOT / "config"
    return None


def config_dir() -> pathlib.Path:
    """The directory of ``takeoff.yaml``, ``simulator.yaml``, ``controller.yaml`` and ``studies/``.

    The installed ``share/hop_sim/config``, found through the ament index; when hop_sim is not
    in the index, the checkout's ``config/`` if this module runs from one, else the place a
    checkout would have it, so that a missing file is reported with a path rather than failing
    here.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return pathlib.Path(get_package_share_directory(PACKAGE)) / "config"
    except (PackageNotFoundError, OSError):  # OSError: no AMENT_PREFIX_PATH at all
        return _checkout_config_dir() or _CHECKOUT_ROOT / "config"


def config_file(name: str) -> pathlib.Path:
    """One file of `config_dir()`, e.g. ``config_file("simulator.yaml")``."""
    return config_dir() / name

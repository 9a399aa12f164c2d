"""``python -m wbt_ros.node``: same as ``wbt-node``."""

from . import main

raise SystemExit(main())

"""Root pytest configuration: doctests of ``src/pfields`` skip the torch layer without torch."""

import importlib.util

collect_ignore_glob = [] if importlib.util.find_spec("torch") else ["src/pfields/torch/*"]

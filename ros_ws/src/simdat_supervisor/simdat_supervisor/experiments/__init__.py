"""The paper's experiments as commands (``simdat experiment NAME``), one module each.

Every experiment writes a folder with a table (``table.csv``, also printed as Markdown) and PNG
plots. Not here yet: ``temporal-gap`` (paper Table I) needs the ``async`` graph mode (issue 7).
"""

from __future__ import annotations

EXPERIMENTS = ('causal-invariance', 'counterfactual', 'brake-response', 'ids-transfer')

"""The paper's experiments, apart from the product: Table 1 (grid world),
Tables 2-3 (docking), the demo and its report. They use :mod:`dockrl.pipeline`;
nothing in the pipeline imports them."""

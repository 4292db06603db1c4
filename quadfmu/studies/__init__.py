"""Studies built on the FMUs and the engine: metrics, the design formulas, plots, the report
and the validation of a third-party plant. Nothing below this layer imports it."""

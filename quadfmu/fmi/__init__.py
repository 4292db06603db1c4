"""The FMI layer on the host: building the FMUs, the SSP and the container FMU, checking the
signal contract, and driving FMUs with FMPy (the co-simulation master).

It imports the models, the engine and the results, never the studies.
"""

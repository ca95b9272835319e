"""FMU export and co-simulation: the controller and the plant as native C FMI 2.0 / 3.0
co-simulation FMUs, an SSP archive of the loop, and a fixed-step co-simulation master on fmpy.

* :mod:`.spec`      - each model's FMI interface (variables, causality, start values, dependencies),
                      derived from :mod:`nfexp.layout` and a packed experiment;
* :mod:`.cgen`      - the generated C headers (slot names from the layout, sizes, variable table);
* :mod:`.describe`  - modelDescription.xml (FMI 2 / 3) and buildDescription.xml;
* :mod:`.build`     - compile the C sources (``fmu/`` of the repository) and zip the FMU;
* :mod:`.export`    - ``nfexp fmu export controller|plant|system``;
* :mod:`.ssp`       - the SSP 1.0 system structure of the loop;
* :mod:`.master`    - ``nfexp cosim``: the fixed-step master (Gauss-Seidel for delay 0, Jacobi for delay 1);
* :mod:`.engines`   - running the FMU pair in ecospy and libcosimpy (other FMI engines);
* :mod:`.cli`       - the ``fmu`` and ``cosim`` commands.
"""

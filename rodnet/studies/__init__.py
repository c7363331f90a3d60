"""Studies: small functions that compute what a paper reproduction plots.

Each study module returns branches and arrays (no plotting); the notebooks in
``notebooks/`` call them and draw. :mod:`rodnet.studies.bigon` serves
``notebooks/01_bigon.ipynb`` (paper section 5 and the inside-out flip appendix).
"""

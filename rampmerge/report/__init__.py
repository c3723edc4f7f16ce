"""Looking at results: the one-run plot (``rampmerge plot``), side-by-side comparison of two runs or two sweeps
(``rampmerge compare``) and the commented default config (``rampmerge config show``).

A face, like :mod:`rampmerge.cli` and :mod:`rampmerge.figures`: it reads finished output folders and the config
classes; nothing in the library imports it. The sub-commands are added by :mod:`rampmerge.report.cli`.
"""

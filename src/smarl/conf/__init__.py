"""smarl's Hydra configuration, shipped inside the package (``pkg://smarl.conf``).

Groups mirror the code: ``algo/`` (:mod:`smarl.algos`), ``env/`` (:mod:`smarl.envs`),
``schedule/`` (:mod:`smarl.schedules`), ``improve/`` (:mod:`smarl.improve`, after training),
``experiment/`` (variants), ``hydra/`` (launchers, sweepers). The repository root's ``conf``
is a link to this folder.
"""

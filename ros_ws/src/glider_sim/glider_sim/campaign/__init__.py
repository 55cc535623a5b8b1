"""Monte Carlo campaigns of fast-time flights on Dask (``python -m glider_sim campaign``).

A campaign spec (YAML, :mod:`glider_sim.campaign.spec`) names a mission, a vehicle, fixed
parameters, a grid and per-run draws of parameters (the flat names the nodes use), the
number of runs, a master seed, the success criteria and the metrics to keep. Each run is
the shipped parameter files plus its overrides, built through the configs and flown by
:func:`glider_sim.fast_time.fly` (:mod:`glider_sim.campaign.worker`); its metrics are in
:mod:`glider_sim.campaign.metrics`. :mod:`glider_sim.campaign.runner` runs the campaign
on an embedded ``LocalCluster`` or any Dask scheduler, stores the runs as they finish,
resumes and writes the results table and summary; :mod:`glider_sim.campaign.plot` draws
the standard studies. See docs/campaigns.md.
"""

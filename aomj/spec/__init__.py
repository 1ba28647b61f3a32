"""Reading problem files, one module per concept, over one validation vocabulary.

:mod:`~aomj.spec.fields` (typed fields with errors naming file, field and valid choices),
:mod:`~aomj.spec.model` (the names a spec can use), :mod:`~aomj.spec.state` (``[state]``,
``[metric]``), :mod:`~aomj.spec.start`, :mod:`~aomj.spec.goals`, :mod:`~aomj.spec.controls`,
:mod:`~aomj.spec.costs` (``[cost]``, ``[heuristic]``), :mod:`~aomj.spec.obstacles`,
:mod:`~aomj.spec.view` (``[view]``, ``[steering]``, ``[sst]``) and :mod:`~aomj.spec.planners`.
:func:`aomj.problem.load_problem` runs them in order. No module here imports the planners.
"""

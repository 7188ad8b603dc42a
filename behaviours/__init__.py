"""py_trees behaviours and conditions that wrap the skills of :mod:`skills`.

* :mod:`behaviours.skill_behaviour` — the life of a skill inside a tree (start, step, cancel),
  (``Sleep`` is BT.CPP's, :class:`behaviours.bt.timing.Sleep`, on the tree's clock);
* :mod:`behaviours.pick_place` — SH, SHP, TE, G, TL and R with typed ports, plus the recovery
  actions ``SearchClear`` (a fresh look that never uses memory, parking the arm if it hides the
  cube) and ``PutDown`` (set the held cube back where it was picked);
* :mod:`behaviours.conditions` — ``Holding(cube)``, ``On(a, b)`` and ``AtLevel(cube, base, level)``;
* :mod:`behaviours.places` — places as targets: ``LocatePad`` (a marked pad, from the bench's map)
  and ``FindFreeSpot`` (a free spot of the table), written under ``/places``;
* :mod:`behaviours.teleop` — the mobile-base teleoperation behaviours;
* :mod:`behaviours.control` — BehaviorTree.CPP's control nodes that py_trees spells differently
  (``ReactiveSequence``, ``ReactiveFallback``, ``RetryUntilSuccessful``, ``ForceFailure``);
* :mod:`behaviours.registry` — the one registry and factory of node types (every node above,
  with its XML tag, kind and ports), used by the compiler and the XML import/export;
* :mod:`behaviours.ports` — port wiring in BT.CPP's attribute syntax; :mod:`behaviours.errors`
  — :class:`ProgramError`.

Blackboard: ``/cubes/<colour>`` holds the latest :class:`skills.perception.CubeEstimate` of a
cube, ``/held`` the colour of the cube in the hand (``None`` when empty).  The arm is given at
set-up time: ``py_trees.trees.BehaviourTree(root).setup(arm=arm)``.
"""

"""BehaviorTree.CPP 4's standard nodes as py_trees behaviours, with BT.CPP 4.10's semantics.

One idea per module: :mod:`~behaviours.bt.base` (BT.CPP's node life on py_trees'),
:mod:`~behaviours.bt.controls`, :mod:`~behaviours.bt.parallel`, :mod:`~behaviours.bt.decorators`,
:mod:`~behaviours.bt.timing` (on :mod:`~behaviours.bt.clock`, the tree's clock),
:mod:`~behaviours.bt.actions`, :mod:`~behaviours.bt.prepost` (the ``_skipIf``... attributes),
:mod:`~behaviours.bt.script` (the script language), :mod:`~behaviours.bt.blackboard` (scopes
and ``{key}`` references), :mod:`~behaviours.bt.recorder` (run logs) and
:mod:`~behaviours.bt.catalogue` (tag -> class -> ports, and what is refused).

========================  ===========================================  ==========================================
tag                        attributes (default)                         semantics
========================  ===========================================  ==========================================
Sequence                   —                                            all succeed; resumes a RUNNING child; a
                                                                        FAILURE restarts from the first
SequenceWithMemory         —                                            as Sequence; after a FAILURE resumes there
ReactiveSequence           —                                            re-ticks from the first child every tick;
                                                                        one running child at a time
Fallback                   —                                            first SUCCESS wins; resumes a RUNNING child
ReactiveFallback           —                                            re-ticks higher priorities every tick
Parallel                   success_count (-1), failure_count (1)        thresholds; negative = n + count + 1
ParallelAll                max_failures (1)                             all children finish; FAILURE if that many failed
IfThenElse                 —                                            2-3 children; condition decided once
WhileDoElse                —                                            2-3 children; condition every tick
Switch2 … Switch6          variable, case_1 … case_N                    first equal case, else the last child
Inverter                   —                                            SUCCESS <-> FAILURE
ForceSuccess/ForceFailure  —                                            a finished child gives SUCCESS / FAILURE
Repeat                     num_cycles (-1 for ever)                     repeat while it succeeds
RetryUntilSuccessful       num_attempts (-1 for ever)                   retry while it fails
KeepRunningUntilFailure    —                                            RUNNING until the child fails
RunOnce                    then_skip (true)                             the child runs once; then skipped
Timeout                    msec                                         fail and halt the child after msec (tree clock)
Delay                      delay_msec                                   tick the child after delay_msec (tree clock)
Precondition               if, else (FAILURE)                           start the child only if the script is true
Script                     code                                         run the script; SUCCESS
ScriptCondition            code                                         SUCCESS if the script is true
AlwaysSuccess/AlwaysFailure —                                           one tick
SetBlackboard              value, output_key                            write value into output_key
UnsetBlackboard            key                                          remove the entry key
Sleep                      msec                                         RUNNING for msec of the tree clock
(any node)                 _failureIf _successIf _skipIf _while         pre-conditions (scripts)
(any node)                 _onSuccess _onFailure _onHalted _post        post-conditions (scripts)
========================  ===========================================  ==========================================

SKIPPED: a node that ends its tick ``INVALID`` (py_trees' IDLE) was skipped; only these controls
understand it.  Nodes name themselves by their tag when no name is given, as BT.CPP does.
"""

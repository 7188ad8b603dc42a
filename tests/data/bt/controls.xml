<?xml version="1.0" encoding="UTF-8"?>
<!-- Groot2-style: every standard control and decorator node, scripts and the pre/post-condition attributes -->
<root BTCPP_format="4">
  <BehaviorTree ID="Everything">
    <Sequence name="everything">
      <SetBlackboard output_key="mode" value="2"/>
      <Script code="n := 0; halted := false; posts := 0; skipped := 0"/>
      <Parallel name="both" success_count="2" failure_count="1">
        <Delay delay_msec="100"><AlwaysSuccess/></Delay>
        <Timeout msec="500"><Sleep msec="200"/></Timeout>
      </Parallel>
      <ParallelAll max_failures="2"><AlwaysSuccess/><ForceSuccess><AlwaysFailure/></ForceSuccess></ParallelAll>
      <IfThenElse><ScriptCondition code="mode == '2'"/><Script code="n += 1"/><AlwaysFailure/></IfThenElse>
      <WhileDoElse><ScriptCondition code="n &gt; 5"/><AlwaysFailure/><Script code="n += 1"/></WhileDoElse>
      <Switch2 variable="{mode}" case_1="1" case_2="2">
        <AlwaysFailure/><Script code="n += 1"/><AlwaysFailure/>
      </Switch2>
      <SequenceWithMemory><AlwaysSuccess/><Script code="n += 1"/></SequenceWithMemory>
      <ReactiveSequence><ScriptCondition code="n &gt;= 4"/><AlwaysSuccess/></ReactiveSequence>
      <ReactiveFallback><AlwaysFailure/><AlwaysSuccess/></ReactiveFallback>
      <Fallback><Inverter><AlwaysSuccess/></Inverter><ForceFailure><AlwaysSuccess/></ForceFailure><AlwaysSuccess/></Fallback>
      <Repeat num_cycles="3"><Script code="n += 1"/></Repeat>
      <RetryUntilSuccessful num_attempts="-1"><ScriptCondition code="n += 1; n &gt;= 10"/></RetryUntilSuccessful>
      <Inverter><KeepRunningUntilFailure><ScriptCondition code="n += 1; n &lt; 12"/></KeepRunningUntilFailure></Inverter>
      <RunOnce then_skip="true"><Script code="n += 1"/></RunOnce>
      <Precondition if="n &gt; 0" else="FAILURE"><AlwaysSuccess/></Precondition>
      <AlwaysSuccess name="skipped one" _skipIf="n &gt; 0" _description="never runs"/>
      <AlwaysFailure name="failing" _failureIf="false" _successIf="true" _onSuccess="posts += 1" _post="posts += 10"/>
      <ForceSuccess><AlwaysFailure name="on failure" _while="true" _onFailure="skipped := 1"/></ForceSuccess>
      <ForceSuccess><Timeout msec="100"><Sleep msec="1000" _onHalted="halted := true"/></Timeout></ForceSuccess>
      <UnsetBlackboard key="mode"/>
    </Sequence>
  </BehaviorTree>
</root>

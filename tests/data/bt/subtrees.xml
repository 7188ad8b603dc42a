<?xml version="1.0" encoding="UTF-8"?>
<!-- Groot2-style: several trees, SubTree remapping ({key}, {=}, {@key}, literals), _autoremap, an unused tree -->
<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main" _description="counts picks through two subtrees">
    <Sequence name="main v1.2 (all)">
      <Script code="target := 'red'; level := 1; picks := 0; @base := 'table'" _description="set up the blackboard"/>
      <SubTree ID="Pick" name="pick.one" cube="{target}" speed="0.5" level="{=}" home="{@base}"/>
      <SubTree ID="Count" _autoremap="true"/>
      <ScriptCondition code="picks == 2 &amp;&amp; target == 'red!' &amp;&amp; level == 2"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Pick">
    <Sequence>
      <Script code="cube := cube + '!'; level := level + 1; home := home + '?'; picks_here := speed * 2"/>
      <SubTree ID="Count" name="count inside" picks="{@picks}"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Count">
    <Script name="count" code="picks += 1"/>
  </BehaviorTree>
  <BehaviorTree ID="Unused">
    <AlwaysFailure/>
  </BehaviorTree>
  <TreeNodesModel/>
</root>

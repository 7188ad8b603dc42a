<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="Main">
  <include path="included/pick.xml"/>
  <BehaviorTree ID="Main">
    <Sequence>
      <Script code="picked := 0"/>
      <SubTree ID="Pick" _autoremap="true"/>
    </Sequence>
  </BehaviorTree>
</root>

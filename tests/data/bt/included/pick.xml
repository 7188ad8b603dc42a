<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4">
  <include path="count.xml"/>
  <BehaviorTree ID="Pick">
    <SubTree ID="CountPick" _autoremap="true"/>
  </BehaviorTree>
</root>

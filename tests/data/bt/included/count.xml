<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4">
  <BehaviorTree ID="CountPick">
    <Script code="picked += 1"/>
  </BehaviorTree>
</root>

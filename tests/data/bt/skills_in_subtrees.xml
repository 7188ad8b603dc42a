<?xml version="1.0" encoding="UTF-8"?>
<!-- the project's skill nodes inside subtrees: {@cubes/red} is the root's cubes/red, {=} the key named like the port -->
<root BTCPP_format="4" main_tree_to_execute="Stack">
  <BehaviorTree ID="Stack">
    <Sequence name="stack red on blue">
      <Search name="SH red v1.2 (survey)" colour="red" estimate="{cubes/red}"/>
      <Search name="SH blue v1.2 (survey)" colour="blue" estimate="{cubes/blue}"/>
      <SubTree ID="PickRed" name="pick red"/>
      <SubTree ID="PlaceOnBlue" name="place red on blue" estimate="{cubes/blue}"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="PickRed">
    <Sequence name="pick red">
      <TransportEmpty name="TE red" estimate="{@cubes/red}"/>
      <SearchPrecisely name="SHP red" colour="red" estimate="{@cubes/red}" refined="{@cubes/red}"/>
      <Grasp name="G red" colour="red" estimate="{@cubes/red}" _description="the pinch"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="PlaceOnBlue">
    <Sequence name="place red on blue">
      <TransportLoaded name="TL red->blue" colour="red" onto="{estimate}"/>
      <SearchPrecisely name="SHP blue" colour="blue" estimate="{=}" refined="{estimate}"/>
      <Release name="R red on blue" colour="red" onto="{estimate}"/>
    </Sequence>
  </BehaviorTree>
</root>

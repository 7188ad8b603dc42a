<?xml version="1.0" encoding="UTF-8"?>
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence name="stack red on blue, green on red">
      <Sequence name="look at the table">
        <Search name="SH red (survey)" colour="red" estimate="{cubes/red}" />
        <Search name="SH blue (survey)" colour="blue" estimate="{cubes/blue}" />
        <Search name="SH green (survey)" colour="green" estimate="{cubes/green}" />
      </Sequence>
      <RetryUntilSuccessful name="build (up to 2 repairs)" num_attempts="3">
        <Sequence name="build">
          <Fallback name="1 red on blue">
            <Fallback name="1 red on blue already?">
              <Sequence name="look: green at level 2?">
                <SearchClear name="SH green (look)" colour="green" estimate="{cubes/green}" />
                <AtLevel name="green at level 2 on blue?" cube="{cubes/green}" base="{cubes/blue}" level="2" />
              </Sequence>
              <Sequence name="look: red at level 1?">
                <SearchClear name="SH red (look)" colour="red" estimate="{cubes/red}" />
                <AtLevel name="red at level 1 on blue?" cube="{cubes/red}" base="{cubes/blue}" level="1" />
              </Sequence>
            </Fallback>
            <Sequence name="1 put red on blue">
              <RetryUntilSuccessful name="1 carry red to blue (2 attempts)" num_attempts="2">
                <Sequence name="1 carry red to blue">
                  <Fallback name="1 red in hand">
                    <Holding name="holding red" cube="red" />
                    <RetryUntilSuccessful name="1 pick red (3 attempts)" num_attempts="3">
                      <Sequence name="1 pick red">
                        <Search name="SH red" colour="red" estimate="{cubes/red}" />
                        <TransportEmpty name="TE red" estimate="{cubes/red}" />
                        <SearchPrecisely name="SHP red" colour="red" estimate="{cubes/red}" refined="{cubes/red}" />
                        <Fallback name="G red or let red settle">
                          <Grasp name="G red" colour="red" estimate="{cubes/red}" />
                          <ForceFailure name="then fail (red)">
                            <Sleep name="let red settle" msec="1000" />
                          </ForceFailure>
                        </Fallback>
                      </Sequence>
                    </RetryUntilSuccessful>
                  </Fallback>
                  <Search name="SH blue" colour="blue" estimate="{cubes/blue}" />
                  <Fallback name="TL red-&gt;blue or let red settle">
                    <TransportLoaded name="TL red-&gt;blue" colour="red" onto="{cubes/blue}" />
                    <ForceFailure name="then fail (red)">
                      <Sleep name="let red settle" msec="1000" />
                    </ForceFailure>
                  </Fallback>
                </Sequence>
              </RetryUntilSuccessful>
              <Fallback name="SHP blue or put red back">
                <SearchPrecisely name="SHP blue" colour="blue" estimate="{cubes/blue}" refined="{cubes/blue}" />
                <ForceFailure name="then fail (red put back)">
                  <PutDown name="put red back" colour="red" at="{cubes/red}" />
                </ForceFailure>
              </Fallback>
              <Release name="R red on blue" colour="red" onto="{cubes/blue}" />
              <SearchPrecisely name="SHP red (check)" colour="red" estimate="{cubes/blue}" refined="{cubes/red}" />
              <Fallback name="red on blue? or let red settle">
                <On name="red on blue?" a="{cubes/red}" b="{cubes/blue}" />
                <ForceFailure name="then fail (red)">
                  <Sleep name="let red settle" msec="1000" />
                </ForceFailure>
              </Fallback>
            </Sequence>
          </Fallback>
          <Fallback name="2 green on red">
            <Sequence name="2 green on red already?">
              <SearchClear name="SH green (look)" colour="green" estimate="{cubes/green}" />
              <AtLevel name="green at level 2 on blue?" cube="{cubes/green}" base="{cubes/blue}" level="2" />
            </Sequence>
            <Sequence name="2 put green on red">
              <RetryUntilSuccessful name="2 carry green to red (2 attempts)" num_attempts="2">
                <Sequence name="2 carry green to red">
                  <Fallback name="2 green in hand">
                    <Holding name="holding green" cube="green" />
                    <RetryUntilSuccessful name="2 pick green (3 attempts)" num_attempts="3">
                      <Sequence name="2 pick green">
                        <Search name="SH green" colour="green" estimate="{cubes/green}" />
                        <TransportEmpty name="TE green" estimate="{cubes/green}" />
                        <SearchPrecisely name="SHP green" colour="green" estimate="{cubes/green}" refined="{cubes/green}" />
                        <Fallback name="G green or let green settle">
                          <Grasp name="G green" colour="green" estimate="{cubes/green}" />
                          <ForceFailure name="then fail (green)">
                            <Sleep name="let green settle" msec="1000" />
                          </ForceFailure>
                        </Fallback>
                      </Sequence>
                    </RetryUntilSuccessful>
                  </Fallback>
                  <Search name="SH red" colour="red" estimate="{cubes/red}" />
                  <Fallback name="TL green-&gt;red or let green settle">
                    <TransportLoaded name="TL green-&gt;red" colour="green" onto="{cubes/red}" />
                    <ForceFailure name="then fail (green)">
                      <Sleep name="let green settle" msec="1000" />
                    </ForceFailure>
                  </Fallback>
                </Sequence>
              </RetryUntilSuccessful>
              <Fallback name="red still at level 1? or put green back">
                <Sequence name="red still at level 1?">
                  <SearchPrecisely name="SHP red" colour="red" estimate="{cubes/red}" refined="{cubes/red}" />
                  <AtLevel name="red at level 1 on blue?" cube="{cubes/red}" base="{cubes/blue}" level="1" />
                </Sequence>
                <ForceFailure name="then fail (green put back)">
                  <PutDown name="put green back" colour="green" at="{cubes/green}" />
                </ForceFailure>
              </Fallback>
              <Release name="R green on red" colour="green" onto="{cubes/red}" />
              <SearchPrecisely name="SHP green (check)" colour="green" estimate="{cubes/red}" refined="{cubes/green}" />
              <Fallback name="green on red? or let green settle">
                <On name="green on red?" a="{cubes/green}" b="{cubes/red}" />
                <ForceFailure name="then fail (green)">
                  <Sleep name="let green settle" msec="1000" />
                </ForceFailure>
              </Fallback>
            </Sequence>
          </Fallback>
          <Sequence name="tower intact?">
            <SearchClear name="SH green (look)" colour="green" estimate="{cubes/green}" />
            <AtLevel name="green at level 2 on blue?" cube="{cubes/green}" base="{cubes/blue}" level="2" />
          </Sequence>
        </Sequence>
      </RetryUntilSuccessful>
    </Sequence>
  </BehaviorTree>
  <TreeNodesModel>
    <Condition ID="AtLevel">
      <input_port name="cube" type="CubeEstimate">a fresh estimate of the cube to check</input_port>
      <input_port name="base" type="CubeEstimate">the estimate of the tower's bottom cube</input_port>
      <input_port name="level" type="int">how many cubes below it: 1 = on the base</input_port>
      <input_port name="size" type="double" default="0.05">cube edge, m: the height of one level</input_port>
      <input_port name="tolerance" type="double" default="0.01">allowed height error, m</input_port>
      <input_port name="over" type="double" default="0.025">allowed horizontal distance from the base's centre, m</input_port>
    </Condition>
    <Action ID="Grasp">
      <input_port name="colour" type="std::string">colour of the cube this therblig acts on</input_port>
      <input_port name="estimate" type="CubeEstimate">the cube to grasp (refined by SHP)</input_port>
    </Action>
    <Condition ID="Holding">
      <input_port name="cube" type="std::string">colour of the cube that should be in the hand</input_port>
    </Condition>
    <Condition ID="On">
      <input_port name="a" type="CubeEstimate">the estimate of the upper cube</input_port>
      <input_port name="b" type="CubeEstimate">the estimate of the lower cube</input_port>
      <input_port name="size" type="double" default="0.05">cube edge, m: the height of a above b</input_port>
      <input_port name="tolerance" type="double" default="0.01">allowed error in height and horizontally, m</input_port>
    </Condition>
    <Action ID="PutDown">
      <input_port name="colour" type="std::string">colour of the cube this therblig acts on</input_port>
      <input_port name="at" type="CubeEstimate">where on the table to set it (where it was picked)</input_port>
    </Action>
    <Action ID="Release">
      <input_port name="colour" type="std::string">colour of the cube this therblig acts on</input_port>
      <input_port name="onto" type="CubeEstimate">the cube to put it on</input_port>
    </Action>
    <Action ID="Search">
      <input_port name="colour" type="std::string">colour of the cube this therblig acts on</input_port>
      <output_port name="estimate" type="CubeEstimate">where the top camera sees the cube (written on success)</output_port>
    </Action>
    <Action ID="SearchClear">
      <input_port name="colour" type="std::string">colour of the cube this therblig acts on</input_port>
      <output_port name="estimate" type="CubeEstimate">where the top camera sees the cube now (written on success)</output_port>
    </Action>
    <Action ID="SearchPrecisely">
      <input_port name="colour" type="std::string">colour of the cube this therblig acts on</input_port>
      <input_port name="estimate" type="CubeEstimate">where the cube is believed to be</input_port>
      <input_port name="full_view" type="double" default="0.0">share of the top face that must show (0: any sighting)</input_port>
      <output_port name="refined" type="CubeEstimate">where the wrist camera sees the cube (written on success)</output_port>
    </Action>
    <Action ID="TransportEmpty">
      <input_port name="estimate" type="CubeEstimate">the cube to reach</input_port>
    </Action>
    <Action ID="TransportLoaded">
      <input_port name="colour" type="std::string">colour of the cube this therblig acts on</input_port>
      <input_port name="onto" type="CubeEstimate">the cube to carry it to</input_port>
    </Action>
  </TreeNodesModel>
</root>

<root BTCPP_format="4">
  <BehaviorTree ID="put-down">
    <SubTree ID="place-and-confirm" _autoremap="true"/>
  </BehaviorTree>
</root>

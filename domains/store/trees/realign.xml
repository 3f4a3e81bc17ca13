<root BTCPP_format="4">
  <BehaviorTree ID="realign">
    <Sequence>
      <PickUp name="pick" robot="{r}" item="{i}" at="{l}"/>
      <Realign name="turn" robot="{r}" item="{i}" at="{l}"/>
      <SubTree ID="place-and-confirm" _autoremap="true"/>
    </Sequence>
  </BehaviorTree>
</root>

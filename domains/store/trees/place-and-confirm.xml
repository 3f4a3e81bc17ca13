<root BTCPP_format="4">
  <!-- every action that puts an item down ends so: PutDown, then a ScanRow of the location
       that confirms the row (a shared subtree, not an action) -->
  <BehaviorTree ID="place-and-confirm">
    <Sequence>
      <PutDown name="place" robot="{r}" item="{i}" at="{l}"/>
      <ScanRow name="confirm" robot="{r}" row="{l}"/>
    </Sequence>
  </BehaviorTree>
</root>

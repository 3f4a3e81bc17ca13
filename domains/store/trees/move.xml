<root BTCPP_format="4">
  <!-- drive the base to the target location -->
  <BehaviorTree ID="move">
    <NavigateTo name="navigate" robot="{r}" from="{from}" goal="{to}"/>
  </BehaviorTree>
</root>

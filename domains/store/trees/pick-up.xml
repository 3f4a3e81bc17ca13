<root BTCPP_format="4">
  <!-- the grasp stages; a failed grasp is not retried here: the executor learns what the
       robot sees and replans, so the report shows every failure -->
  <BehaviorTree ID="pick-up">
    <PickUp name="pick" robot="{r}" item="{i}" at="{l}"/>
  </BehaviorTree>
</root>

<?xml version='1.0' encoding='UTF-8'?>
<nodes>
  <node id="main_start" x="625.000" y="501.875" type="dead_end"/>
  <node id="ramp_start" x="628.038" y="461.520" type="dead_end"/>
  <node id="P" x="825.000" y="501.875" type="priority"/>
  <node id="O" x="1000.000" y="501.875" type="priority"/>
  <node id="main_end" x="1150.000" y="501.875" type="dead_end"/>
</nodes>

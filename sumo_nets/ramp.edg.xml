<?xml version='1.0' encoding='UTF-8'?>
<edges>
  <edge id="main_adjust" numLanes="1" spreadType="right" shape="625.000,501.875 825.000,501.875" speed="25.000" width="3.750" priority="2" from="main_start" to="P"/>
  <edge id="merge_zone" numLanes="2" spreadType="right" shape="825.000,501.875 1000.000,501.875" speed="25.000" width="3.750" priority="2" from="P" to="O"/>
  <edge id="main_out" numLanes="1" spreadType="right" shape="1000.000,501.875 1150.000,501.875" speed="25.000" width="3.750" priority="2" from="O" to="main_end"/>
  <edge id="ramp" numLanes="1" spreadType="center" shape="628.038,461.520 825.000,496.250" speed="25.000" width="3.750" priority="1" from="ramp_start" to="P"/>
</edges>

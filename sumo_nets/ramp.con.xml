<?xml version='1.0' encoding='UTF-8'?>
<connections>
  <connection fromLane="0" toLane="1" from="main_adjust" to="merge_zone"/>
  <connection fromLane="1" toLane="0" from="merge_zone" to="main_out"/>
  <connection fromLane="0" toLane="0" from="ramp" to="merge_zone"/>
</connections>

<?xml version='1.0' encoding='UTF-8'?>
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="gear crack" containers="1">
   <Container>
    <DockSplitter orientation="-" count="4" sizes="0.250;0.250;0.250;0.250">
     <DockArea name="depth ratio">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" bottom="0" top="1" />
       <limitY />
       <curve name="/gear/crack/depth_ratio" color="#1f77b4" />
       <curve name="/gear/crack/depth_low" color="#d62728" />
       <curve name="/gear/crack/depth_high" color="#2ca02c" />
      </plot>
     </DockArea>
     <DockArea name="tooth">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" bottom="0" top="1" />
       <limitY />
       <curve name="/gear/crack/tooth_id" color="#1f77b4" />
       <curve name="/gear/crack/runner_up_tooth" color="#d62728" />
      </plot>
     </DockArea>
     <DockArea name="indicators">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" bottom="0" top="1" />
       <limitY />
       <curve name="/gear/crack/crest_factor" color="#1f77b4" />
       <curve name="/gear/crack/impulse_factor" color="#d62728" />
       <curve name="/gear/crack/clearance_factor" color="#2ca02c" />
       <curve name="/gear/crack/s_r" color="#ff7f0e" />
       <curve name="/gear/crack/s_alpha" color="#9467bd" />
      </plot>
     </DockArea>
     <DockArea name="pinion speed [rpm]">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" bottom="0" top="1" />
       <limitY />
       <curve name="/gear/crack/pinion_speed_rpm" color="#1f77b4" />
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0" />
 </tabbed_widget>
 <use_relative_time_offset enabled="1" />
 <Plugins>
  <plugin ID="ROS2 Topic Subscriber">
   <use_header_stamp value="false" />
   <discard_large_arrays value="true" />
   <max_array_size value="100" />
   <boolean_strings_to_number value="true" />
   <remove_suffix_from_strings value="true" />
   <selected_topics value="/gear/crack" />
  </plugin>
 </Plugins>
 <previouslyLoaded_Datafiles />
 <previouslyLoaded_Streamer name="ROS2 Topic Subscriber" />
 <customMathEquations />
 <snippets />
</root>

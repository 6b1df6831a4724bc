<Config Version="4">
   <Robot Name="PSM1" NumOfActuator="7" NumOfJoint="7" SN="31817">
      <Actuator ActuatorID="0" AxisID="0" BoardID="6" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32746" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.246209" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248" Unit="deg"/>
            <BitsToDeltaPosSI Offset="0" Scale="-1359.29" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="14400" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="99.442555" Scale="-43.7070711504"  Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="6" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32825" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.240807" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248" Unit="deg" />
            <BitsToDeltaPosSI Offset="0" Scale="-1359.29" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="14400" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="66.348513" Scale="-29.0276025929" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="6" Type="Prismatic">
         <Drive>
            <AmpsToBits Offset="32855" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.247694" Scale="0.000190738" />
            <NmToAmps Scale="0.067828" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00129629"  Unit="mm"/>
            <BitsToDeltaPosSI Offset="0" Scale="3982.21" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="14400" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="-9.904304" Scale="59.3199811656"  Unit="mm"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="6" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32853" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.273198" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574"  Unit="deg"/>
            <BitsToDeltaPosSI Offset="0" Scale="-23610.59" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="4000" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="178.048464014" Scale="-78.3389483003"  Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="4" AxisID="0" BoardID="7" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32840" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.236917" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574"  Unit="deg"/>
            <BitsToDeltaPosSI Offset="0" Scale="-23610.59" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="4000" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="176.842129623" Scale="-77.7212238086"  Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="5" AxisID="1" BoardID="7" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32734" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.225871" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574"  Unit="deg"/>
            <BitsToDeltaPosSI Offset="0" Scale="23610.59" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="4000" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="174.605767115" Scale="-77.5706403207"  Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="6" AxisID="2" BoardID="7" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32962" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.267841" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574"  Unit="deg"/>
            <BitsToDeltaPosSI Offset="0" Scale="23610.59" />
            <BitsToDeltaT Offset="0" Scale="-1.000" />
            <CountsPerTurn Value="4000" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="175.103252389" Scale="-78.2929270062"  Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Potentiometers Position="Actuators">
         <Tolerance Axis="0" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="1" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="2" Distance="5.00" Latency="0.01" Unit="mm" />
         <Tolerance Axis="3" Distance="5.00" Latency="0.16" Unit="deg" />
         <Tolerance Axis="4" Distance="5.00" Latency="0.16" Unit="deg" />
         <Tolerance Axis="5" Distance="7.00" Latency="1.6" Unit="deg" />
         <Tolerance Axis="6" Distance="10.00" Latency="1.6" Unit="deg" />
      </Potentiometers>
   </Robot>
   <DigitalIn BitID="0" BoardID="6" Debounce="0.2" Name="PSM1-SUJClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="2" BoardID="6" Debounce="0.2" Name="PSM1-ManipClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="7" BoardID="7" Debounce="1.5" Name="PSM1-Tool" Pressed="1" Trigger="all" />
   <DigitalIn BitID="10" BoardID="7" Debounce="1.5" Name="PSM1-Adapter" Pressed="1" Trigger="all" />
   <DallasChip BoardID="7" Name="PSM1-Dallas" />
</Config>

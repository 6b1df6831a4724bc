<Config Version="4">
   <Robot Name="PSM3" NumOfActuator="7" NumOfJoint="7" SN="25389">
      <Actuator ActuatorID="0" AxisID="0" BoardID="10" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32950" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.256059" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="99.431096" Scale="-43.6617283216" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="10" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32867" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.246579" Scale="-0.000190738" />
            <NmToAmps Scale="0.404089" />
            <MaxCurrent Unit="A" Value="1.340" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="65.643775" Scale="-28.6542137912" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="10" Type="Prismatic">
         <Drive>
            <AmpsToBits Offset="32947" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.258939" Scale="0.000190738" />
            <NmToAmps Scale="0.067828" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00129629" Unit="mm"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="-12.354005" Scale="59.1861381352" Unit="mm"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="10" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32831" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.263641" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="173.743649902" Scale="-78.1959917336" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="4" AxisID="0" BoardID="11" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32890" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.238700" Scale="-0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="174.993886129" Scale="-77.998418521" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="5" AxisID="1" BoardID="11" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32813" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.234099" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="176.123167315" Scale="-78.4963111353" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="6" AxisID="2" BoardID="11" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="33028" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.272045" Scale="0.000190738" />
            <NmToAmps Scale="1.949705" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="173.762880965" Scale="-78.7541308356" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Potentiometers Position="Actuators">
         <Tolerance Axis="0" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="1" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="2" Distance="5.00" Latency="0.01" Unit="mm" />
         <Tolerance Axis="3" Distance="10.00" Latency="0.1" Unit="deg" />
         <Tolerance Axis="4" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="5" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="6" Distance="5.00" Latency="0.01" Unit="deg" />
      </Potentiometers>
   </Robot>
   <DigitalIn BitID="0" BoardID="10" Debounce="0.2" Name="PSM3-SUJClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="2" BoardID="10" Debounce="0.2" Name="PSM3-ManipClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="7" BoardID="11" Debounce="1.5" Name="PSM3-Tool" Pressed="1" Trigger="all" />
   <DigitalIn BitID="10" BoardID="11" Debounce="1.5" Name="PSM3-Adapter" Pressed="1" Trigger="all" />
   <DallasChip BoardID="7" Name="PSM3-Dallas" />
</Config>

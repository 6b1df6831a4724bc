<?xml version="1.0" encoding="utf-8"?>
<Config Version="4">
   <Robot Name="PSM2" NumOfActuator="7" NumOfJoint="7" SN="29130">
      <Actuator ActuatorID="0" AxisID="0" BoardID="8" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738"/>
            <NmToAmps Scale="0.404089"/>
            <MaxCurrent Unit="A" Value="1.340"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="98.548741" Scale="-44.346840" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="8" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738"/>
            <NmToAmps Scale="0.404089"/>
            <MaxCurrent Unit="A" Value="1.340"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00044248" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="65.964631" Scale="-29.344826" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="8" Type="Prismatic">
         <Drive>
            <AmpsToBits Offset="32768" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738"/>
            <NmToAmps Scale="0.067828"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00129629" Unit="mm"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-14.817006" Scale="59.693309" Unit="mm"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="8" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738"/>
            <NmToAmps Scale="1.949705"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="180.097824" Scale="-78.864091" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="4" AxisID="0" BoardID="9" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738"/>
            <NmToAmps Scale="1.949705"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00768574" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="173.955716" Scale="-77.221306" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="5" AxisID="1" BoardID="9" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738"/>
            <NmToAmps Scale="1.949705"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="177.995069" Scale="-78.478167" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="6" AxisID="2" BoardID="9" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738"/>
            <NmToAmps Scale="1.949705"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00768574" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="176.551215" Scale="-78.916243" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Potentiometers Position="Actuators">
         <Tolerance Axis="0" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="1" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="2" Distance="5.00" Latency="0.01" Unit="mm"/>
         <Tolerance Axis="3" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="4" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="5" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="6" Distance="5.00" Latency="0.01" Unit="deg"/>
      </Potentiometers>
   </Robot>
   <DigitalIn BitID="0" BoardID="8" Debounce="0.2" Name="PSM2-SUJClutch" Pressed="1"
              Trigger="all"/>
   <DigitalIn BitID="2" BoardID="8" Debounce="0.2" Name="PSM2-ManipClutch" Pressed="1"
              Trigger="all"/>
   <DigitalIn BitID="7" BoardID="9" Debounce="1.5" Name="PSM2-Tool" Pressed="1" Trigger="all"/>
   <DigitalIn BitID="10" BoardID="9" Debounce="1.5" Name="PSM2-Adapter" Pressed="1"
              Trigger="all"/>
   <DallasChip BoardID="9" Name="PSM2-Dallas"/>
</Config>
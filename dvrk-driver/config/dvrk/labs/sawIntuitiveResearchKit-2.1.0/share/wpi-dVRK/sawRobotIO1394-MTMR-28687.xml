<?xml version="1.0" encoding="utf-8"?>
<Config Version="4">
   <Robot Name="MTMR" NumOfActuator="7" NumOfJoint="7" SN="28687">
      <Actuator ActuatorID="0" AxisID="0" BoardID="2" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738"/>
            <NmToAmps Scale="0.360054"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.00141933" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-186.159717" Scale="76.084395" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="2" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738"/>
            <NmToAmps Scale="0.457720"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00180433" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-145.863595" Scale="76.058319" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="2" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738"/>
            <NmToAmps Scale="0.382238"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00150678" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-157.471720" Scale="75.797559" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="2" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738"/>
            <NmToAmps Scale="2.168191"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.00854701" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="225.774019" Scale="-76.079180" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="4" AxisID="0" BoardID="3" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738"/>
            <NmToAmps Scale="6.092286"/>
            <MaxCurrent Unit="A" Value="0.590"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.16963209" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-131.264631" Scale="78.869306" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="5" AxisID="1" BoardID="3" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.25" Scale="0.000190738"/>
            <NmToAmps Scale="6.092286"/>
            <MaxCurrent Unit="A" Value="0.590"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="0.16963209" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-176.591322" Scale="78.952749" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="6" AxisID="2" BoardID="3" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32768" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.25" Scale="-0.000190738"/>
            <NmToAmps Scale="17.791632"/>
            <MaxCurrent Unit="A" Value="0.407"/>
         </Drive>
         <Encoder>
            <BitsToPosSI Scale="-0.33926417" Unit="deg"/>
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-104.679389" Scale="40.086552" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Potentiometers Position="Joints">
         <Tolerance Axis="0" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="1" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="2" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="3" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="4" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="5" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="6" Distance="0.00" Latency="0.00" Unit="deg"/>
      </Potentiometers>
      <Coupling Value="1">
         <ActuatorToJointPosition>
            <Row Val="1.0000 0.0000 0.0000 0.0000 0.0000 0.0000 0.0000"/>
            <Row Val="0.0000 1.0000 0.0000 0.0000 0.0000 0.0000 0.0000"/>
            <Row Val="0.0000 -1.0000 1.0000 0.0000 0.0000 0.0000 0.0000"/>
            <Row Val="0.0000 0.6697 -0.6697 1.0000 0.0000 0.0000 0.0000"/>
            <Row Val="0.0000 0.0000 0.0000 0.0000 1.0000 0.0000 0.0000"/>
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.0000 1.0000 0.0000"/>
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.0000 0.0000 1.0000"/>
         </ActuatorToJointPosition>
      </Coupling>
   </Robot>
</Config>
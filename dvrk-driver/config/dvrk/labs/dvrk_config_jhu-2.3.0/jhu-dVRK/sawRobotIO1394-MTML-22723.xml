<?xml version="1.0"?>
<Config Version="5">
   <Robot Name="MTML" HardwareVersion="QLA1" NumOfActuator="7" NumOfJoint="7" SN="22723">
      <Actuator ActuatorID="0" AxisID="0" BoardID="0" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32947" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.278305" Scale="-0.000190738"/>
            <NmToAmps Scale="0.360054"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00141933" Unit="deg"/>
            <PositionLimitsSoft Lower="-40.0" Upper="65.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-142.861926338" Scale="75.5882237088" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="0" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32881" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.266204" Scale="0.000190738"/>
            <NmToAmps Scale="0.457720"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00180433" Unit="deg"/>
            <PositionLimitsSoft Lower="-18.0" Upper="65.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-132.887801615" Scale="75.3436480377" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="0" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32880" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.250384" Scale="0.000190738"/>
            <NmToAmps Scale="0.382238"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00150678" Unit="deg"/>
            <PositionLimitsSoft Lower="-15.0" Upper="42.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-141.652185754" Scale="76.1262232707" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="0" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32959" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.262524" Scale="0.000190738"/>
            <NmToAmps Scale="2.168191"/>
            <MaxCurrent Unit="A" Value="0.670"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00854701" Unit="deg"/>
            <PositionLimitsSoft Lower="-240.0" Upper="120.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="98.581184244" Scale="-76.3082168328" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="4" AxisID="0" BoardID="1" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32893" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.266881" Scale="-0.000190738"/>
            <NmToAmps Scale="6.092286"/>
            <MaxCurrent Unit="A" Value="0.590"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.16963209" Unit="deg"/>
            <PositionLimitsSoft Lower="-95.0" Upper="185.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="227.038324334" Scale="-79.2651643089" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="5" AxisID="1" BoardID="1" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32857" Scale="5242.88"/>
            <BitsToFeedbackAmps Offset="-6.263794" Scale="0.000190738"/>
            <NmToAmps Scale="6.092286"/>
            <MaxCurrent Unit="A" Value="0.590"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.16963209" Unit="deg"/>
            <PositionLimitsSoft Lower="-45.0" Upper="45.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-67.5744726758" Scale="78.953444858" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="6" AxisID="2" BoardID="1" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32883" Scale="-5242.88"/>
            <BitsToFeedbackAmps Offset="6.254743" Scale="-0.000190738"/>
            <NmToAmps Scale="17.791632"/>
            <MaxCurrent Unit="A" Value="0.407"/>
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.33926417" Unit="deg"/>
            <PositionLimitsSoft Lower="-475.0" Upper="445.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05"/>
            <VoltsToPosSI Offset="-112.182743364" Scale="51.1125248814" Unit="deg"/>
         </AnalogIn>
      </Actuator>
      <Potentiometers Position="Joints">
         <Tolerance Axis="0" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="1" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="2" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="3" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="4" Distance="5.00" Latency="5.00" Unit="deg"/>
         <Tolerance Axis="5" Distance="5.00" Latency="0.01" Unit="deg"/>
         <Tolerance Axis="6" Distance="0.00" Latency="0.00" Unit="deg"/>
         <JointToActuatorPosition>
            <Row Val="1.0000 0.0000 0.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 1.0000 0.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 1.0000 1.0000 0.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.6697 1.0000 0.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 1.0000 0.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.0000 1.0000 0.0000" />
            <Row Val="0.0000 0.0000 0.0000 0.0000 0.0000 0.0000 1.0000" />
         </JointToActuatorPosition>>
      </Potentiometers>
    </Robot>
</Config>

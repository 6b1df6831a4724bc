<Config Version="5">
   <Robot Name="ECM" HardwareVersion="QLA1" NumOfActuator="4" NumOfJoint="4" SN="29738">
      <Actuator ActuatorID="0" AxisID="0" BoardID="4" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="33190" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.271378" Scale="0.000190738" />
            <NmToAmps Scale="0.035014" />
            <MaxCurrent Unit="A" Value="0.943" />
         </Drive>
         <AnalogBrake AxisID="0" BoardID="5">
            <AmpsToBits Offset="32986" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.282439" Scale="0.000190738" />
            <MaxCurrent Unit="A" Value="0.250" />
            <ReleaseCurrent Unit="A" Value="0.250" />
            <ReleaseTime Value="2.000" />
            <ReleasedCurrent Unit="A" Value="0.080" />
            <EngagedCurrent Unit="A" Value="0.000" />
         </AnalogBrake>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00037500" Unit="deg" />
            <PositionLimitsSoft Lower="-90.0" Upper="90.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="-131.486194" Scale="59.1681145459" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="1" AxisID="1" BoardID="4" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32673" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.206897" Scale="0.000190738" />
            <NmToAmps Scale="0.035014" />
            <MaxCurrent Unit="A" Value="0.943" />
         </Drive>
         <AnalogBrake AxisID="1" BoardID="5">
            <AmpsToBits Offset="32980" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.263764" Scale="0.000190738" />
            <MaxCurrent Unit="A" Value="0.220" />
            <ReleaseCurrent Unit="A" Value="0.220" />
            <ReleaseTime Value="2.000" />
            <ReleasedCurrent Unit="A" Value="0.070" />
            <EngagedCurrent Unit="A" Value="0.000" />
         </AnalogBrake>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.00037500" Unit="deg" />
            <PositionLimitsSoft Lower="-45.0" Upper="64.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="-74.953651" Scale="38.2218607003" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="2" AxisID="2" BoardID="4" Type="Prismatic">
         <Drive>
            <AmpsToBits Offset="33058" Scale="-5242.88" />
            <BitsToFeedbackAmps Offset="6.272967" Scale="-0.000190738" />
            <NmToAmps Scale="0.008307" />
            <MaxCurrent Unit="A" Value="0.670" />
         </Drive>
         <AnalogBrake AxisID="2" BoardID="5">
            <AmpsToBits Offset="33078" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.293983" Scale="0.000190738" />
            <MaxCurrent Unit="A" Value="1.20" />
            <ReleaseCurrent Unit="A" Value="1.20" />
            <ReleaseTime Value="2.000" />
            <ReleasedCurrent Unit="A" Value="0.200" />
            <EngagedCurrent Unit="A" Value="0.000" />
         </AnalogBrake>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="-0.00357188" Unit="mm" />
            <PositionLimitsSoft Lower="0.0" Upper="255.0" Unit="mm" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="439.879189" Scale="-138.015055562" Unit="mm" />
         </AnalogIn>
      </Actuator>
      <Actuator ActuatorID="3" AxisID="3" BoardID="4" Type="Revolute">
         <Drive>
            <AmpsToBits Offset="32736" Scale="5242.88" />
            <BitsToFeedbackAmps Offset="-6.205240" Scale="0.000190738" />
            <NmToAmps Scale="0.673064" />
            <MaxCurrent Unit="A" Value="0.590" />
         </Drive>
         <Encoder VelocitySource="FIRMWARE">
            <BitsToPosSI Scale="0.01874063" Unit="deg" />
            <PositionLimitsSoft Lower="-89.0" Upper="89.0" Unit="deg" />
         </Encoder>
         <AnalogIn>
            <BitsToVolts Offset="0" Scale="6.86646e-05" />
            <VoltsToPosSI Offset="102.142275" Scale="-45.4908647942" Unit="deg" />
         </AnalogIn>
      </Actuator>
      <Potentiometers Position="Actuators">
         <Tolerance Axis="0" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="1" Distance="5.00" Latency="0.01" Unit="deg" />
         <Tolerance Axis="2" Distance="5.00" Latency="0.05" Unit="mm" />
         <Tolerance Axis="3" Distance="5.00" Latency="0.01" Unit="deg" />
      </Potentiometers>
   </Robot>
   <DigitalIn BitID="0" BoardID="4" Debounce="0.2" Name="ECM-ManipClutch" Pressed="1" Trigger="all" />
   <DigitalIn BitID="2" BoardID="4" Debounce="0.2" Name="ECM-SUJClutch" Pressed="1" Trigger="all" />
</Config>
